"""Synthetic MERL data: exact noise-free values, noise statistics, correlation length, seeds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from sgdstat.data.merl_io import INVALID_STORED, bin_angles, read_merl, write_merl
from sgdstat.data.reference import published_params, published_sgd
from sgdstat.data.synth import (
    NoiseModel,
    gaussian_random_field,
    material_params,
    params_from_sgd,
    synthesize,
)
from sgdstat.geometry import dirs_from_half_diff
from sgdstat.models.beckmann import beckmann_D
from sgdstat.models.cook_torrance import brdf
from sgdstat.models.ggx import ggx_D
from sgdstat.models.sgd import sgd_D, sgd_P22
from sgdstat.models.specs.sgd import half_max_slope2

SMALL = (30, 24, 40)
MEDIUM = (45, 45, 90)


def _grid(dims):
    return np.meshgrid(*bin_angles(dims), indexing="ij")


def _log_residuals(values, model, params, dims):
    """log(obs / model) per channel on the valid samples with a positive model value."""
    out = []
    for c in range(3):
        f = brdf(model, params[c], *_grid(dims))
        ok = (values[c] >= 0) & (f > 0)
        out.append(np.log(values[c][ok] / f[ok]))
    return out


# --------------------------------------------------------------------------- noise-free
@pytest.mark.parametrize(
    "model, dims", [("sgd", (45, 30, 60)), ("beckmann", (90, 90, 180)), ("ggx", (17, 9, 33))]
)
def test_noise_free_file_equals_model_at_bin_angles(tmp_path, model, dims):
    params = material_params(model, "alum-bronze")
    m = synthesize(model, "alum-bronze", dims=dims, noise=NoiseModel(kind="none"))
    path = tmp_path / "clean.binary"
    write_merl(path, m.values)
    back = read_merl(path)
    th, td, pd = _grid(dims)
    wi, wo = dirs_from_half_diff(th, td, pd)
    above = (wi[..., 2] > 1e-10) & (wo[..., 2] > 1e-10)
    for c in range(3):
        f = brdf(model, params[c], th, td, pd)
        # the scale round trip stored = f / s, f' = stored * s costs at most two ulp
        np.testing.assert_allclose(back[c][above], f[above], rtol=1e-12, atol=0)
        # below the horizon: stored invalid, as in MERL
        np.testing.assert_array_equal(back[c][~above], INVALID_STORED)


def test_params_may_be_one_or_three_mappings():
    p = published_params("red-plastic", "green")
    one = synthesize("sgd", p, dims=SMALL, noise=NoiseModel(kind="none"))
    three = synthesize("sgd", [p, p, p], dims=SMALL, noise=NoiseModel(kind="none"))
    np.testing.assert_array_equal(one.values, three.values)
    np.testing.assert_array_equal(one.values[0], one.values[2])
    with pytest.raises(ValueError, match="three"):
        synthesize("sgd", [p, p], dims=SMALL)
    with pytest.raises(ValueError, match="model"):
        synthesize("phong", p, dims=SMALL)
    with pytest.raises(KeyError, match="no-such"):
        synthesize("sgd", "no-such-material", dims=SMALL)


# --------------------------------------------------------------------------- noise
def test_lognormal_sigma_matches_requested():
    sigma = 0.08
    params = material_params("beckmann", "red-plastic")
    m = synthesize("beckmann", params, dims=MEDIUM,
                   noise=NoiseModel(kind="lognormal", sigma=sigma), seed=3)
    for r in _log_residuals(m.values, "beckmann", params, MEDIUM):
        assert np.std(r) == pytest.approx(sigma, rel=0.02)
        assert abs(np.mean(r)) < 5 * sigma / np.sqrt(r.size)
        assert stats.kstest(r[::7] / sigma, "norm").pvalue > 1e-3


def test_gaussian_cbrt_noise_is_the_default_likelihoods():
    """cbrt(obs) - cbrt(model) is N(0, sigma^2) in cube-root units, whatever the value."""
    sigma = 0.01
    params = material_params("sgd", "green-plastic")
    m = synthesize("sgd", params, dims=MEDIUM, noise=NoiseModel(kind="gaussian-cbrt",
                                                                sigma=sigma), seed=5)
    clean = synthesize("sgd", params, dims=MEDIUM, noise=NoiseModel(kind="none"), seed=5)
    for c in range(3):
        ok = clean.values[c] >= 0
        r = np.cbrt(m.values[c][ok]) - np.cbrt(clean.values[c][ok])
        assert np.std(r) == pytest.approx(sigma, rel=0.02)
        assert abs(np.mean(r)) < 5 * sigma / np.sqrt(r.size)
        assert stats.kstest(r[::7] / sigma, "norm").pvalue > 1e-3
        big = clean.values[c][ok] > np.quantile(clean.values[c][ok], 0.9)
        assert np.std(r[big]) == pytest.approx(sigma, rel=0.05)  # homoscedastic


def test_gaussian_log_noise_is_the_log_likelihoods():
    """ln(1 + obs cos_i) - ln(1 + model cos_i) is N(0, sigma^2), computed here from the
    bin angles (not through sgdstat.data.scales)."""
    sigma = 0.02
    params = material_params("sgd", "green-plastic")
    m = synthesize("sgd", params, dims=MEDIUM, noise=NoiseModel(kind="gaussian-log",
                                                                sigma=sigma), seed=5)
    clean = synthesize("sgd", params, dims=MEDIUM, noise=NoiseModel(kind="none"), seed=5)
    th, td, pd = np.meshgrid(*bin_angles(MEDIUM), indexing="ij")
    wi, _ = dirs_from_half_diff(th, td, pd)
    for c in range(3):
        ok = clean.values[c] >= 0
        cos_i = wi[..., 2][ok]
        r = np.log(1 + m.values[c][ok] * cos_i) - np.log(1 + clean.values[c][ok] * cos_i)
        assert np.std(r) == pytest.approx(sigma, rel=0.02)
        assert abs(np.mean(r)) < 5 * sigma / np.sqrt(r.size)
        assert stats.kstest(r[::7] / sigma, "norm").pvalue > 1e-3
    with pytest.raises(ValueError, match="needs cos_i"):
        NoiseModel(kind="gaussian-log").simulate(np.ones(3), np.random.default_rng(0))


def test_student_t_scale_matches_requested():
    sigma, dof = 0.05, 4.0
    params = material_params("ggx", "blue-acrylic")
    noise = NoiseModel(kind="student-t", sigma=sigma, dof=dof)
    m = synthesize("ggx", params, dims=MEDIUM, noise=noise, seed=4)
    for r in _log_residuals(m.values, "ggx", params, MEDIUM):
        # robust scale estimate: the interquartile range of t_dof is 2 t.ppf(0.75)
        iqr = np.subtract(*np.percentile(r, [75, 25]))
        assert iqr / (2 * stats.t.ppf(0.75, dof)) == pytest.approx(sigma, rel=0.02)
        assert stats.kstest(r[::7] / sigma, "t", args=(dof,)).pvalue > 1e-3


def _autocorr_length(g, max_lag):
    """Correlation length from the empirical autocorrelation along both axes.

    Least-squares fit of log rho(r) = -r^2 / (2 L^2) over lags 1..max_lag.
    """
    g = g - g.mean()
    var = np.mean(g * g)
    lags = np.arange(1, max_lag + 1)
    rho = np.array(
        [0.5 * (np.mean(g[r:] * g[:-r]) + np.mean(g[:, r:] * g[:, :-r])) / var for r in lags]
    )
    slope = np.sum(lags**2 * np.log(rho)) / np.sum(lags**4.0)
    return np.sqrt(-1.0 / (2.0 * slope))


@pytest.mark.parametrize("corr_length", [3.0, 7.5])
def test_correlated_component_length_and_sigma(corr_length):
    dims = (240, 240, 2)  # phi_d = 0 and pi/2; the pi/2 slice is above the horizon
    corr_sigma = 0.1
    params = material_params("beckmann", "white-paint")
    noise = NoiseModel(kind="none", corr_length=corr_length, corr_sigma=corr_sigma)
    m = synthesize("beckmann", params, dims=dims, noise=noise, seed=5)
    estimates = []
    for c in range(3):
        f = brdf("beckmann", params[c], *_grid(dims))
        g = np.log(m.values[c][:, :, 1] / f[:, :, 1])
        assert np.all(m.values[c][:, :, 1] > 0)
        # the component is shared by the phi_d of a (theta_h, theta_d) bin
        both = m.values[c][:, :, 0] > 0
        np.testing.assert_allclose(np.log(m.values[c][:, :, 0][both] / f[:, :, 0][both]), g[both])
        assert np.std(g) == pytest.approx(corr_sigma, rel=0.1)
        estimates.append(_autocorr_length(g, int(corr_length)))
    assert np.mean(estimates) == pytest.approx(corr_length, rel=0.1)
    for est in estimates:
        assert est == pytest.approx(corr_length, rel=0.1)


def test_random_field_covariance_over_many_draws():
    # ensemble route: the variance and lag-L correlation over independent draws
    rng = np.random.default_rng(9)
    draws = np.array([gaussian_random_field((40, 30), 4.0, 0.3, rng) for _ in range(400)])
    assert np.var(draws[:, 20, 15]) == pytest.approx(0.09, rel=0.2)
    a, b = draws[:, 10:30, 5:25].ravel(), draws[:, 14:34, 5:25].ravel()
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(np.exp(-0.5), abs=0.03)


def test_random_field_3d_covariance_over_many_draws():
    # the same ensemble route on a 3-D grid, lag L along each axis in turn
    rng = np.random.default_rng(10)
    draws = np.array([gaussian_random_field((14, 12, 16), 2.0, 0.5, rng) for _ in range(400)])
    assert np.var(draws[:, 7, 6, 8]) == pytest.approx(0.25, rel=0.2)
    for axis in range(3):
        a = np.take(draws, np.arange(0, 10), axis=axis + 1).ravel()
        b = np.take(draws, np.arange(2, 12), axis=axis + 1).ravel()
        assert np.corrcoef(a, b)[0, 1] == pytest.approx(np.exp(-0.5), abs=0.03)


def test_dropout_rate_and_invalid_marking():
    rate = 0.2
    noise = NoiseModel(kind="lognormal", sigma=0.05, dropout=rate)
    clean = synthesize("sgd", "alum-bronze", dims=MEDIUM, noise=NoiseModel(kind="none"))
    m = synthesize("sgd", "alum-bronze", dims=MEDIUM, noise=noise, seed=6)
    above = clean.values[0] >= 0
    for c in range(3):
        assert np.all(m.values[c][~above] == INVALID_STORED)
        dropped = np.count_nonzero(m.values[c][above] < 0)
        n = np.count_nonzero(above)
        assert abs(dropped - rate * n) < 5 * np.sqrt(n * rate * (1 - rate))
        np.testing.assert_array_equal(m.values[c][above & (m.values[c] < 0)], INVALID_STORED)


@pytest.mark.parametrize(
    "kwargs, fault",
    [
        ({"kind": "gauss"}, "kind"),
        ({"kind": "student-t"}, "dof"),
        ({"sigma": -1.0}, "sigma"),
        ({"corr_length": 0.0}, "corr_length"),
        ({"corr_sigma": -0.1}, "corr_sigma"),
        ({"dropout": 1.0}, "dropout"),
    ],
)
def test_noise_model_validation(kwargs, fault):
    with pytest.raises(ValueError, match=fault):
        NoiseModel(**kwargs)


# --------------------------------------------------------------------------- seeds
def test_same_seed_same_bytes(tmp_path):
    noise = NoiseModel(
        kind="student-t", sigma=0.1, dof=5, corr_length=2, corr_sigma=0.05, dropout=0.1
    )
    paths = []
    for n, seed in enumerate((17, 17, 18)):
        m = synthesize("ggx", "nickel", dims=SMALL, noise=noise, seed=seed)
        paths.append(tmp_path / f"s{n}.binary")
        write_merl(paths[-1], m.values)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()
    # channels draw independent noise
    r = _log_residuals(read_merl(paths[0]), "ggx", material_params("ggx", "nickel"), SMALL)
    assert not np.array_equal(r[0][:50], r[1][:50])


# --------------------------------------------------------------------------- parameters
def test_half_max_slope_from_p22():
    table = published_sgd()
    rows = table[table["p"] < 0.95].iloc[::17]
    for alpha, p in zip(rows["alpha"], rows["p"], strict=True):
        x = half_max_slope2(alpha, p)
        assert 0 < x <= alpha * np.log(2)
        ratio = sgd_P22(x, alpha, p) / sgd_P22(0.0, alpha, p)
        assert ratio == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize("material", ["alum-bronze", "alumina-oxide", "chrome", "white-paint"])
def test_derived_lobes_have_the_sgd_half_width(material):
    for c in range(3):
        sgd = published_params(material, c)
        x = half_max_slope2(sgd["alpha"], sgd["p"])
        theta = np.arctan(np.sqrt(x))
        m = params_from_sgd("beckmann", sgd)["m"]
        a = params_from_sgd("ggx", sgd)["alpha"]
        # D cos^4 is the squared-slope density up to a constant: half of its peak at theta
        half_b = beckmann_D(theta, m) * np.cos(theta) ** 4 / beckmann_D(0.0, m)
        half_g = ggx_D(theta, a) * np.cos(theta) ** 4 / ggx_D(0.0, a)
        assert half_b == pytest.approx(0.5, rel=1e-9)
        assert half_g == pytest.approx(0.5, rel=1e-9)
        for model in ("beckmann", "ggx"):
            derived = params_from_sgd(model, sgd)
            for k in ("rho_d", "rho_s", "F0", "F1"):
                assert derived[k] == sgd[k]
    assert params_from_sgd("sgd", sgd) == sgd


def test_beckmann_is_exact_for_p_zero():
    sgd = dict(rho_d=0.1, rho_s=0.3, alpha=0.04, p=0.0, F0=0.1, F1=0.0)
    assert params_from_sgd("beckmann", sgd)["m"] == pytest.approx(0.2, rel=1e-15)
    theta = np.linspace(0.0, 1.4, 50)
    np.testing.assert_allclose(beckmann_D(theta, 0.2), sgd_D(theta, 0.04, 0.0), rtol=1e-12)
