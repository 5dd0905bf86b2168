"""Unit tests of sgdstat.posterior.scale (residual correlation lengths, power posterior)."""

import numpy as np
import pytest
from scipy.signal import lfilter

from sgdstat.posterior.scale import (
    axis_autocorrelation,
    correlation_lengths,
    long_run_inflation,
    scale_correction,
)


def ar1_field(shape, phis, seed, burn=60):
    """Separable AR(1) field: correlation phi_a**|lag| along axis a, unit variance."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(tuple(s + burn for s in shape))
    for axis, phi in enumerate(phis):
        x = lfilter([np.sqrt(1 - phi**2)], [1, -phi], x, axis=axis)
    return x[burn:, burn:, burn:]


def grid_indices(shape):
    return np.indices(shape).reshape(3, -1).T


def test_ar1_correlation_lengths_match_theory():
    shape, phis = (40, 40, 80), (0.5, 0.0, 0.7)
    x = ar1_field(shape, phis, seed=1)
    taus = correlation_lengths(x.reshape(-1), grid_indices(shape))
    expected = [(1 + p) / (1 - p) for p in phis]  # 3, 1, 5.67
    # sd of tau estimates from 128000 cells is a few percent; 8% relative tolerance
    np.testing.assert_allclose(taus, expected, rtol=0.08)


def test_missing_cells_do_not_bias():
    shape, phis = (40, 40, 80), (0.5, 0.0, 0.7)
    x = ar1_field(shape, phis, seed=1).reshape(-1)
    idx = grid_indices(shape)
    keep = np.random.default_rng(4).random(x.size) < 0.7
    np.testing.assert_allclose(
        correlation_lengths(x[keep], idx[keep], shape=shape), [3.0, 1.0, 17 / 3], rtol=0.08
    )


def test_white_noise_gives_n_eff_close_to_n():
    shape = (30, 30, 60)
    x = np.random.default_rng(5).standard_normal(shape).reshape(-1)
    corr = scale_correction("power", x, grid_indices(shape))
    assert corr.n == x.size
    assert 0.95 < corr.temper <= 1.0
    assert corr.n_eff == pytest.approx(corr.n * corr.temper)


def test_power_temper_is_inverse_product_of_lengths():
    shape = (40, 40, 80)
    x = ar1_field(shape, (0.5, 0.5, 0.5), seed=6).reshape(-1)
    corr = scale_correction("power", x, grid_indices(shape))
    # separable field: the 3-D sum of the autocorrelation is the product of the axes' sums
    assert corr.temper == pytest.approx(1 / np.prod(corr.corr_length), rel=0.1)
    assert corr.temper == pytest.approx(1 / 27, rel=0.2)
    d = corr.as_dict()
    assert d["method"] == "power" and len(d["corr_length"]) == 3


def test_power_temper_of_white_plus_correlated_noise():
    """iid noise plus a smooth 3-D field (equal variances): the integrated autocorrelation
    is 1 + r (sum_l rho_field(l) - 1) with r = 1/2 and sum_l exp(-|l|^2 / 2) = 2.5066^3,
    larger than the product of the per-axis lengths (which assumes a separable field);
    and an ensemble of fields confirms it as the variance inflation of a sample mean."""
    from sgdstat.synth import gaussian_random_field

    shape = (30, 30, 60)
    idx = grid_indices(shape)
    rng = np.random.default_rng(12)
    kappa = 1 + 0.5 * (sum(np.exp(-(k**2) / 2) for k in range(-6, 7)) ** 3 - 1)
    means, tempers, products = [], [], []
    for _ in range(40):
        x = rng.standard_normal(shape) + gaussian_random_field(shape, 1.0, 1.0, rng)
        corr = scale_correction("power", x.reshape(-1), idx)
        tempers.append(corr.temper)
        products.append(1 / np.prod(corr.corr_length))
        means.append(x.mean())
    assert 1 / np.mean(tempers) == pytest.approx(kappa, rel=0.1)
    assert np.mean(products) > 1.4 * np.mean(tempers)
    n = np.prod(shape)
    # variance of the mean of 40 draws: sampling error of a variance estimate ~ sqrt(2/40)
    assert np.var(means) * n / 2.0 == pytest.approx(kappa, rel=0.5)


def test_none_method_and_errors():
    x = np.arange(10.0)
    assert scale_correction("none", x).temper == 1.0
    with pytest.raises(ValueError, match="unknown scale method"):
        scale_correction("iid", x)
    with pytest.raises(ValueError, match="grid indices"):
        scale_correction("power", x)
    with pytest.raises(ValueError, match="share a grid cell"):
        correlation_lengths(np.ones(2), np.zeros((2, 3), dtype=int))


def test_axis_autocorrelation_lag_zero_and_linear_trend():
    field = np.broadcast_to(np.linspace(-1, 1, 20)[:, None, None], (20, 3, 3)).copy()
    rho = axis_autocorrelation(field, np.ones_like(field), axis=0, max_lag=5)
    assert rho[0] == 1.0
    assert rho[1] > 0.85 and np.all(np.diff(rho) < 0)  # a smooth trend: long correlation


def test_long_run_inflation_of_correlated_scores():
    shape = (40, 40, 80)
    idx = grid_indices(shape)
    iid = np.random.default_rng(7).standard_normal((idx.shape[0], 2))
    lam = long_run_inflation(iid, idx, shape=shape, bandwidth=(2, 2, 2))
    np.testing.assert_allclose(lam, 1.0, atol=0.1)  # 125 lags, sd ~ sqrt(125 / 128000) ~ 0.03
    ar = ar1_field(shape, (0.5, 0.0, 0.0), seed=8).reshape(-1, 1)
    both = np.column_stack([ar, iid[:, 0]])
    lam = long_run_inflation(both, idx, shape=shape, bandwidth=(4, 0, 0))
    # AR(1) with phi = 0.5 summed to |lag| <= 4: 1 + 2 (0.5 + 0.25 + 0.125 + 0.0625) = 2.875
    assert lam[-1] == pytest.approx(2.875, rel=0.1) and lam[0] == pytest.approx(1.0, abs=0.1)


def test_sandwich_method_needs_jacobian_and_gives_temper():
    shape = (20, 20, 20)
    idx = grid_indices(shape)
    x = ar1_field(shape, (0.6, 0.0, 0.0), seed=9).reshape(-1)
    with pytest.raises(ValueError, match="Jacobian"):
        scale_correction("sandwich", x, idx, shape=shape)
    corr = scale_correction("sandwich", x, idx, shape=shape, jacobian=np.ones((x.size, 1)))
    assert corr.method == "sandwich" and 0 < corr.temper < 0.5  # tau = 4 along axis 0
