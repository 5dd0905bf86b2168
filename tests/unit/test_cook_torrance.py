"""Tests of the Cook-Torrance BRDF (sgdstat.models.cook_torrance), issue item 7."""

import importlib.util

import casadi as ca
import numpy as np
import pytest

from sgdstat.backend import CASADI
from sgdstat.models.cook_torrance import brdf, brdf_dirs, diffuse, specular, visible
from sgdstat.models.distributions import get_distribution
from sgdstat.models.fresnel import fresnel
from sgdstat.models.specs.beckmann import SPEC as BECKMANN_SPEC
from sgdstat.models.specs.ggx import SPEC as GGX_SPEC
from sgdstat.models.specs.sgd import SPEC as SGD_SPEC

SGD, BECKMANN, GGX = (s.distribution for s in (SGD_SPEC, BECKMANN_SPEC, GGX_SPEC))

HAVE_SGD = all(
    importlib.util.find_spec(m) is not None
    for m in ("sgdstat.models.sgd", "sgdstat.models.sgd_table")
)
MODELS = ["beckmann", "ggx"] + (["sgd"] if HAVE_SGD else [])


def _random_params(model, rng, n):
    """Random parameter columns of shape (n,) inside the published ranges."""
    F0 = rng.uniform(0, 1, n)
    p = dict(
        rho_d=rng.uniform(0, 1, n),
        rho_s=rng.uniform(0.01, 2, n),
        F0=F0,
        F1=F0 - rng.uniform(0, 1, n),
    )
    if model == "beckmann":
        p["m"] = rng.uniform(0.02, 1.0, n)
    elif model == "ggx":
        p["alpha"] = rng.uniform(0.02, 1.0, n)
    else:
        p["alpha"] = rng.uniform(0.02, 0.8, n)
        p["p"] = rng.uniform(0.05, 1.2, n)
    return p


def _random_angles(rng, n):
    # MERL-like density: theta_h concentrated near the specular peak
    return (
        rng.uniform(0, 1, n) ** 2 * np.pi / 2,
        rng.uniform(0, np.pi / 2, n),
        rng.uniform(0, np.pi, n),
    )


def _upper(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_get_distribution():
    assert get_distribution("Beckmann") is BECKMANN
    assert get_distribution(GGX) is GGX
    assert SGD.param_names == ("rho_d", "rho_s", "alpha", "p", "F0", "F1")
    assert BECKMANN.param_names == ("rho_d", "rho_s", "m", "F0", "F1")
    assert GGX.param_names == ("rho_d", "rho_s", "alpha", "F0", "F1")
    with pytest.raises(ValueError, match="beckmann, ggx, sgd"):
        get_distribution("phong")
    with pytest.raises(KeyError, match="missing"):
        BECKMANN.D(0.1, {"alpha": 0.1})


@pytest.mark.parametrize("model", MODELS)
def test_reciprocity(model):
    rng = np.random.default_rng(10)
    n = 2000
    wi, wo = _upper(rng, n), _upper(rng, n)
    p = {k: v[0] for k, v in _random_params(model, rng, 1).items()}
    np.testing.assert_allclose(
        brdf_dirs(model, p, wi, wo), brdf_dirs(model, p, wo, wi), rtol=1e-12, atol=0
    )


@pytest.mark.parametrize("model", MODELS)
def test_matches_formula_from_directions(model):
    """Independent route: cosines and half vector computed from explicit directions."""
    rng = np.random.default_rng(11)
    n = 2000
    wi, wo = _upper(rng, n), _upper(rng, n)
    p = {k: v[0] for k, v in _random_params(model, rng, 1).items()}
    dist = get_distribution(model)
    h = (wi + wo) / np.linalg.norm(wi + wo, axis=1, keepdims=True)
    ref = p["rho_d"] / np.pi + p["rho_s"] / np.pi * fresnel(
        np.sum(wi * h, 1), p["F0"], p["F1"]
    ) * dist.D(np.arccos(h[:, 2]), p) * dist.G1(np.arccos(wi[:, 2]), p) * dist.G1(
        np.arccos(wo[:, 2]), p
    ) / (wi[:, 2] * wo[:, 2])
    np.testing.assert_allclose(brdf_dirs(model, p, wi, wo), ref, rtol=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_diffuse_specular_split_and_horizon_mask(model):
    rng = np.random.default_rng(12)
    ang = _random_angles(rng, 5000)
    ang = (ang[0], ang[1], rng.uniform(-np.pi, np.pi, 5000))
    p = {k: v[0] for k, v in _random_params(model, rng, 1).items()}
    rho = brdf(model, p, *ang)
    np.testing.assert_allclose(rho, diffuse(p, *ang) + specular(model, p, *ang), rtol=1e-15)
    vis = visible(*ang)
    assert 0 < vis.sum() < vis.size
    assert np.all(rho[~vis] == 0) and np.all(rho[vis] >= p["rho_d"] / np.pi)
    assert np.all(np.isfinite(rho))


@pytest.mark.parametrize("model", MODELS)
def test_walker_broadcasting(model):
    rng = np.random.default_rng(13)
    ang = _random_angles(rng, 50)
    cols = _random_params(model, rng, 4)
    batched = brdf(model, {k: v[:, None] for k, v in cols.items()}, *ang)
    assert batched.shape == (4, 50)
    for w in range(4):
        np.testing.assert_allclose(
            batched[w], brdf(model, {k: v[w] for k, v in cols.items()}, *ang), rtol=1e-15
        )


def _symbolic(model, symbol=ca.SX):
    dist = get_distribution(model)
    sym = {k: symbol.sym(k) for k in dist.param_names}
    return dist, sym, ca.vertcat(*[sym[k] for k in dist.param_names])


@pytest.fixture(scope="module")
def numeric_angle_functions():
    """Per model: 10,000 random angle triples and CasADi Functions of the parameters
    (value and Jacobian) built once on them, as a fit does."""
    rng = np.random.default_rng(14)
    out = {}
    for model in MODELS:
        dist, sym, pvec = _symbolic(model)
        ang = _random_angles(rng, 10_000)
        e = brdf(model, sym, *ang, xp=CASADI)
        out[model] = (ang, ca.Function("rho", [pvec], [e, ca.jacobian(e, pvec)]))
    return out


@pytest.mark.parametrize("model", MODELS)
def test_casadi_matches_numpy(model, numeric_angle_functions):
    """10,000 random angle triples, each at 4 random parameter sets."""
    rng = np.random.default_rng(20)
    dist = get_distribution(model)
    ang, f = numeric_angle_functions[model]
    for _ in range(4):
        p = {k: v[0] for k, v in _random_params(model, rng, 1).items()}
        got = np.asarray(f([p[k] for k in dist.param_names])[0]).ravel()
        np.testing.assert_allclose(got, brdf(model, p, *ang), rtol=1e-12, atol=0)


@pytest.mark.parametrize("model", ["beckmann", "ggx"])
def test_casadi_symbolic_angles_match_numpy(model):
    """Angles may be symbols too (closed-form lobes); mapped over 10,000 inputs."""
    rng = np.random.default_rng(19)
    n = 10_000
    dist, sym, pvec = _symbolic(model)
    angs = [ca.SX.sym(s) for s in ("th", "td", "pd")]
    f = ca.Function("rho", [pvec, *angs], [brdf(model, sym, *angs, xp=CASADI)])
    cols = _random_params(model, rng, n)
    ang = _random_angles(rng, n)
    P = np.vstack([cols[k] for k in dist.param_names])
    got = np.asarray(f(P, *(a[None] for a in ang))).ravel()
    np.testing.assert_allclose(got, brdf(model, cols, *ang), rtol=1e-12, atol=0)


@pytest.mark.parametrize("symbol", [ca.SX, ca.MX], ids=["SX", "MX"])
@pytest.mark.parametrize("model", MODELS)
def test_casadi_numeric_angle_columns(model, symbol):
    """Scalar symbolic parameters and (n,) numeric angles give an (n, 1) expression."""
    rng = np.random.default_rng(15)
    dist, sym, pvec = _symbolic(model, symbol)
    ang = _random_angles(rng, 300)
    expr = brdf(model, sym, *ang, xp=CASADI)
    assert expr.shape == (300, 1)
    p = {k: v[0] for k, v in _random_params(model, rng, 1).items()}
    got = np.asarray(ca.Function("f", [pvec], [expr])([p[k] for k in dist.param_names])).ravel()
    np.testing.assert_allclose(got, brdf(model, p, *ang), rtol=1e-12, atol=0)


@pytest.mark.parametrize("seed", [16, 17, 18])
@pytest.mark.parametrize("model", MODELS)
def test_casadi_gradient_matches_finite_differences(model, seed, numeric_angle_functions):
    rng = np.random.default_rng(seed)
    dist = get_distribution(model)
    ang, f = numeric_angle_functions[model]
    ang = tuple(a[:1000] for a in ang)
    p = {k: v[0] for k, v in _random_params(model, rng, 1).items()}
    p0 = np.array([p[k] for k in dist.param_names])
    J = np.asarray(f(p0)[1])[:1000].T  # (npar, n)
    vis = visible(*ang)
    for j, name in enumerate(dist.param_names):
        h = 1e-6 * max(abs(p0[j]), 1e-3)

        def at(delta, name=name, j=j):
            q = dict(p)
            q[name] = p0[j] + delta
            return brdf(model, q, *ang)

        fd = (4 * (at(h / 2) - at(-h / 2)) / h - (at(h) - at(-h)) / (2 * h)) / 3
        # tolerance: 1e-6 relative plus the rounding floor of the difference quotient
        noise = 100 * np.finfo(float).eps * np.abs(brdf(model, p, *ang)) / h
        err = np.abs(J[j] - fd)
        assert np.all(err[vis] <= 1e-6 * np.abs(fd[vis]) + noise[vis]), (
            name,
            np.max(err - 1e-6 * np.abs(fd)),
        )
        assert np.all(J[j][~vis] == 0), name


def test_normal_incidence_is_finite():
    """At theta_i = 0 rounding gives cos theta_i a few ulp above 1; the BRDF stays finite."""
    from sgdstat.predictive import incidence_plane

    theta_o = np.linspace(-1.5, 1.5, 301)
    th, td, pd = incidence_plane(0.0, theta_o)
    for model, params in [
        ("sgd", dict(rho_d=0.1, rho_s=0.5, alpha=0.01, p=0.5, F0=0.1, F1=0.0)),
        ("beckmann", dict(rho_d=0.1, rho_s=0.5, m=0.1, F0=0.1, F1=0.0)),
        ("ggx", dict(rho_d=0.1, rho_s=0.5, alpha=0.1, F0=0.1, F1=0.0)),
    ]:
        assert np.all(np.isfinite(brdf(model, params, th, td, pd))), model
