"""Unit tests of sgdstat.posterior.misfit: the residual field model, each estimator checked
on fields of known correlation and against a brute-force route."""

import numpy as np
import pytest

from sgdstat.posterior.misfit import (
    axis_autocorrelation,
    calibrate_misfit,
    exponential_smooth,
    fit_misfit,
    grid_fields,
    local_scale,
    score_variability,
    simulate_field,
)


def grid_indices(shape):
    return np.indices(shape).reshape(3, -1).T


def test_simulated_field_has_the_stated_correlations():
    shape, lengths = (40, 40, 80), (2.0, 0.5, 8.0)
    x = simulate_field(shape, lengths, np.random.default_rng(1), nugget=0.2)
    assert x.std() == pytest.approx(1.0, abs=0.05)
    mask = np.ones(shape)
    for axis, length in enumerate(lengths):
        rho = axis_autocorrelation(x - x.mean(), mask, axis, 3)
        expected = 0.8 * np.exp(-np.arange(1, 4) / length)
        np.testing.assert_allclose(rho[1:], expected, atol=0.03)


def test_autocorrelation_ignores_empty_cells():
    shape = (40, 40, 80)
    x = simulate_field(shape, (3.0, 1.0, 5.0), np.random.default_rng(2))
    keep = np.random.default_rng(4).random(x.size) < 0.6
    field, mask = grid_fields(x.reshape(-1)[keep], grid_indices(shape)[keep], shape)
    field[mask > 0] -= field[mask > 0].mean()
    rho = axis_autocorrelation(field, mask, 2, 2)
    np.testing.assert_allclose(rho[1:], np.exp(-np.arange(1, 3) / 5.0), atol=0.04)


def test_grid_fields_rejects_shared_cells_and_places_columns():
    idx = np.array([[0, 0, 0], [1, 2, 3]])
    f, m = grid_fields(np.array([[1.0, 2.0], [3.0, 4.0]]), idx, (2, 3, 4))
    assert f.shape == (2, 2, 3, 4) and f[1, 1, 2, 3] == 4.0 and m.sum() == 2
    with pytest.raises(ValueError, match="share"):
        grid_fields(np.ones(2), np.zeros((2, 3), int), (1, 1, 1))
    with pytest.raises(ValueError, match="outside"):
        grid_fields(np.ones(1), np.array([[5, 0, 0]]), (2, 2, 2))


def test_local_scale_follows_a_step_in_the_residual_size():
    shape = (30, 10, 20)
    rng = np.random.default_rng(3)
    r = rng.standard_normal(shape)
    r[:15] *= 10.0  # residuals ten times larger in the first half of theta_h
    s = local_scale(r.reshape(-1), grid_indices(shape), shape, window=(5, 5, 9)).reshape(shape)
    assert np.median(s[:12]) == pytest.approx(10.0, rel=0.1)
    assert np.median(s[18:]) == pytest.approx(1.0, rel=0.1)


@pytest.mark.parametrize("nugget, lengths", [(0.0, (4.0, 2.0, 12.0)), (0.3, (1.5, 6.0, 3.0))])
def test_fit_recovers_nugget_and_lengths(nugget, lengths):
    shape = (50, 50, 100)
    x = simulate_field(shape, lengths, np.random.default_rng(5), nugget=nugget).reshape(-1)
    model = fit_misfit(x, grid_indices(shape), shape, scale=np.full(x.size, x.std()))
    assert model.nugget == pytest.approx(nugget, abs=0.05)
    np.testing.assert_allclose(model.lengths, lengths, rtol=0.2)
    d = model.as_dict()
    assert len(d["autocorrelation"]) == 3 and len(d["lengths"]) == 3


def test_exponential_smooth_matches_an_explicit_sum():
    rng = np.random.default_rng(6)
    f = rng.standard_normal((2, 7, 5))
    out = exponential_smooth(f, 2.5, 1)
    i = np.arange(7)
    kernel = np.exp(-np.abs(i[:, None] - i[None, :]) / 2.5)
    np.testing.assert_allclose(out, np.einsum("ij,ajk->aik", kernel, f), rtol=1e-12)


def test_score_variability_matches_the_explicit_covariance_matrix():
    """J = A^T R A with R the model's correlation matrix of the occupied cells."""
    from sgdstat.posterior.misfit import MisfitModel

    shape = (6, 5, 8)
    idx = grid_indices(shape)
    keep = np.random.default_rng(7).random(len(idx)) < 0.7
    idx = idx[keep]
    rng = np.random.default_rng(8)
    g = rng.standard_normal((len(idx), 3))
    s = rng.uniform(0.5, 2.0, len(idx))
    w = rng.uniform(0.5, 1.5, len(idx))
    model = MisfitModel(window=(3, 3, 3), nugget=0.25, lengths=np.array([1.5, 0.7, 3.0]),
                        empirical=())
    lag = np.abs(idx[:, None, :] - idx[None, :, :])
    corr = 0.75 * np.exp(-np.sum(lag / model.lengths, axis=-1)) + 0.25 * np.eye(len(idx))
    a = (w * s)[:, None] * g
    np.testing.assert_allclose(score_variability(model, g, s, w, idx, shape), a.T @ corr @ a,
                               rtol=1e-10)


@pytest.mark.parametrize("shape, lengths, nugget", [
    ((24, 24, 48), (3.0, 2.0, 6.0), 0.2),
    ((30, 30, 60), (2.0, 8.0, 40.0), 0.1),
])
def test_sandwich_of_a_regression_on_a_correlated_field_matches_monte_carlo(
        shape, lengths, nugget):
    """Least squares of five smooth regressors on a grid with a correlated misfit field:
    the sandwich H^-1 J H^-1 from the misfit model fitted to one realisation's residuals
    (local scale, calibrated by simulation) against the spread of the estimates over 200
    realisations. Averaged over four realisations the ratio is within [0.7, 1.3] (one
    field's estimate of J has sampling error too), while the uncalibrated fit falls below
    0.8 of it, as the calibration's docstring says."""
    idx = grid_indices(shape)
    u = idx / (np.array(shape) - 1.0)
    x = np.column_stack([np.ones(len(idx)), u[:, 0], u[:, 1] ** 2, np.cos(3 * u[:, 2]),
                         u[:, 0] * u[:, 1]])
    rng = np.random.default_rng(9)
    estimates = [np.linalg.lstsq(x, simulate_field(shape, lengths, rng, nugget=nugget)
                                 .reshape(-1), rcond=None)[0] for _ in range(200)]
    mc = np.diag(np.cov(np.array(estimates), rowvar=False))
    h = x.T @ x
    ones = np.ones(len(idx))

    def absorb(field):
        return x @ np.linalg.solve(h, x.T @ field)

    def sandwich(model, s):
        j = score_variability(model, x, s, ones, idx, shape)
        return np.diag(np.linalg.solve(h, np.linalg.solve(h, j).T))

    raw, calibrated = [], []
    for seed in range(10, 14):
        e = simulate_field(shape, lengths, np.random.default_rng(seed), nugget=nugget)
        r = e.reshape(-1) - absorb(e.reshape(-1))
        s = local_scale(r, idx, shape)
        model = fit_misfit(r, idx, shape, scale=s)
        raw.append(np.mean(sandwich(model, s) / mc))
        model, amplitude = calibrate_misfit(model, s, absorb, ones, idx, shape,
                                            np.random.default_rng(seed + 100))
        calibrated.append(np.mean(sandwich(model, amplitude * s) / mc))
    assert 0.7 <= np.mean(calibrated) <= 1.3
    assert np.mean(raw) < 0.8
    assert np.all(sandwich(model, amplitude * s) > 20 * np.diag(np.linalg.inv(h)))  # not iid
