"""Likelihood: definitions against SciPy densities, backends agree, AD gradient vs FD, bad input."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy import special, stats

from sgdstat.backend import CASADI
from sgdstat.data.reductions import subsample
from sgdstat.data.scales import inverse_transform, transform
from sgdstat.data.synth import NoiseModel, synthesize
from sgdstat.fit.likelihood import FitDataError, Likelihood, lgamma, sample_weights
from sgdstat.models.cook_torrance import brdf

DIMS = (12, 12, 24)
BECK = {"rho_d": 0.12, "rho_s": 0.6, "m": 0.25, "F0": 0.08, "F1": 0.02}


@pytest.fixture(scope="module")
def channel():
    mat = synthesize("beckmann", BECK, dims=DIMS,
                     noise=NoiseModel(kind="lognormal", sigma=0.05), seed=3)
    return mat.channel(1)


def _natural(kind, **extra):
    nat = dict(BECK, sigma=0.03)
    if kind == "student_t_cbrt":
        nat["nu"] = 4.0
    nat.update(extra)
    return nat


def test_lgamma_matches_scipy():
    x = np.concatenate([np.geomspace(0.05, 1000.0, 400), [0.5, 1.0, 2.0, 7.5]])
    np.testing.assert_allclose(lgamma(x), special.gammaln(x), rtol=0, atol=1e-11)


@pytest.mark.parametrize("kind", ["gaussian_cbrt", "student_t_cbrt", "gaussian_log"])
def test_loglike_matches_scipy_density(channel, kind):
    lik = Likelihood(channel, "beckmann", kind)
    nat = _natural(kind)
    model = brdf("beckmann", BECK, channel.theta_h, channel.theta_d, channel.phi_d)
    if kind == "gaussian_log":
        r = np.log1p(channel.value * channel.cos_i) - np.log1p(model * channel.cos_i)
    else:
        r = np.cbrt(channel.value) - np.cbrt(model)
    np.testing.assert_allclose(lik.residuals(nat), r, rtol=1e-12, atol=1e-15)
    if kind == "student_t_cbrt":
        ref = stats.t.logpdf(r, df=nat["nu"], scale=nat["sigma"])
    else:
        ref = stats.norm.logpdf(r, scale=nat["sigma"])
    assert lik.loglike(nat) == pytest.approx(ref.sum(), rel=1e-11)
    np.testing.assert_allclose(lik.pointwise_loglike(nat), ref, rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("kind", ["gaussian_cbrt", "student_t_cbrt"])
def test_pointwise_loglike_batched_and_weighted_sum(channel, kind):
    sub = subsample(channel, 300, seed=1)
    lik = Likelihood(sub, "beckmann", kind)
    batch = {k: np.array([v, 1.1 * v]) for k, v in _natural(kind).items()}
    point = lik.pointwise_loglike(batch)
    assert point.shape == (2, lik.n)
    np.testing.assert_allclose(point @ sample_weights(sub), lik.loglike(batch), rtol=1e-12)
    single = {k: float(v[1]) for k, v in batch.items()}
    np.testing.assert_allclose(point[1], lik.pointwise_loglike(single), rtol=1e-14)


@pytest.mark.parametrize("kind", ["gaussian_cbrt", "student_t_cbrt", "gaussian_log"])
def test_casadi_matches_numpy_and_batched(channel, kind):
    lik = Likelihood(channel, "beckmann", kind)
    names = lik.space.names
    nat = _natural(kind)
    y = ca.MX.sym("y", len(names))
    sym = {n: y[i] for i, n in enumerate(names)}
    fn = ca.Function("ll", [y], [lik.loglike(sym, xp=CASADI), lik.objective(sym, xp=CASADI)])
    ll, obj = fn([nat[n] for n in names])
    assert float(ll) == pytest.approx(lik.loglike(nat), rel=1e-12)
    assert float(obj) == pytest.approx(lik.objective(nat), rel=1e-12)
    walkers = {n: np.array([[nat[n]], [nat[n] * 1.1]]) for n in names}
    batched = lik.loglike(walkers)
    assert batched.shape == (2,)
    second = {n: nat[n] * 1.1 for n in names}
    np.testing.assert_allclose(batched, [lik.loglike(nat), lik.loglike(second)], rtol=1e-12)
    flat = lik.loglike({n: v.ravel() for n, v in walkers.items()})
    np.testing.assert_allclose(flat, batched, rtol=1e-14)


@pytest.mark.parametrize("kind", ["gaussian_cbrt", "student_t_cbrt"])
def test_casadi_gradient_vs_central_differences(channel, kind):
    lik = Likelihood(channel, "beckmann", kind)
    space = lik.space
    y0 = space.to_box(_natural(kind, m=0.2, F0=0.1))
    y = ca.MX.sym("y", space.ndim)
    f = lik.objective(space.box_to_natural(y, xp=CASADI), xp=CASADI)
    grad = np.asarray(ca.Function("g", [y], [ca.gradient(f, y)])(y0)).ravel()

    def obj(v):
        return lik.objective({k: float(x) for k, x in space.box_to_natural(v).items()})

    h = 1e-6
    fd = np.array([(obj(y0 + h * e) - obj(y0 - h * e)) / (2 * h) for e in np.eye(space.ndim)])
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-10 * np.max(np.abs(fd)))


def test_counts_act_like_repeated_samples(channel):
    """A sample of count 2 contributes like two copies of it."""
    lik = Likelihood(channel, "beckmann", "student_t_cbrt")
    nat = _natural("student_t_cbrt")
    doubled = channel.take(np.arange(len(channel)), count=2.0 * channel.count)
    idx = np.concatenate([np.arange(len(channel))] * 2)
    repeated = channel.take(idx)
    ll2 = Likelihood(doubled, "beckmann", "student_t_cbrt").loglike(nat)
    assert ll2 == pytest.approx(2 * lik.loglike(nat), rel=1e-12)
    assert Likelihood(repeated, "beckmann", "student_t_cbrt").loglike(nat) == pytest.approx(
        ll2, rel=1e-12)
    sub = subsample(channel, 500, seed=0)
    assert sample_weights(sub).sum() == pytest.approx(len(channel), rel=1e-12)


def test_bad_input_names_material_and_channel(channel):
    empty = channel.take(np.zeros(len(channel), bool))
    with pytest.raises(FitDataError, match=r"synthetic.*green.*no valid sample"):
        Likelihood(empty, "beckmann")
    zeros = channel.take(np.arange(len(channel)), value=np.zeros(len(channel)))
    with pytest.raises(FitDataError, match=r"synthetic.*green.*all-zero"):
        Likelihood(zeros, "sgd")
    bad = channel.value.copy()
    bad[5] = np.nan
    with pytest.raises(FitDataError, match=r"synthetic.*green.*non-finite value"):
        Likelihood(channel.take(np.arange(len(channel)), value=bad), "ggx")
    with pytest.raises(ValueError, match="unknown likelihood kind"):
        Likelihood(channel, "ggx", "laplace")


@pytest.mark.parametrize("kind", ["gaussian_cbrt", "gaussian_log"])
def test_inverse_transform_undoes_the_transform(kind):
    rng = np.random.default_rng(3)
    v = 10.0 ** rng.uniform(-4, 3, 200)
    cos_i = rng.uniform(0.05, 1.0, 200)
    np.testing.assert_allclose(inverse_transform(kind, transform(kind, v, cos_i), cos_i), v,
                               rtol=1e-12)


def test_one_point_evaluates_the_model_once(channel, monkeypatch):
    import sgdstat.models.cook_torrance as ct

    calls = []
    original = ct.brdf_at
    monkeypatch.setattr(ct, "brdf_at", lambda *a, **k: calls.append(1) or original(*a, **k))
    like = Likelihood(channel, "beckmann", "gaussian_cbrt")
    nat = _natural("gaussian_cbrt")
    sigma = like.gaussian_sigma(nat)
    objective = like.objective(nat)
    loglike = like.loglike({**nat, "sigma": sigma})
    assert len(calls) == 1
    fresh = Likelihood(channel, "beckmann", "gaussian_cbrt")
    assert fresh.objective(nat) == objective and fresh.loglike({**nat, "sigma": sigma}) == loglike
    with pytest.raises(ValueError, match="read-only"):
        like.model_values(nat)[0] = 0.0
    other = {**nat, "m": nat["m"] * 1.1}
    assert like.objective(other) != objective and len(calls) == 3  # fresh's call, then other
    assert like.objective(nat) == objective and len(calls) == 4
    like.loglike({k: np.full((2, 1), v) for k, v in {**nat, "sigma": sigma}.items()})
    like.loglike({k: np.full((2, 1), v) for k, v in {**nat, "sigma": sigma}.items()})
    assert len(calls) == 6  # batched points are not kept
