"""Unit tests of sgdstat.posterior.scale: the honest scale of a channel.

Synthetic GGX channels on an 18 x 18 x 36 grid (about 7,800 samples): with the
likelihood's own iid noise the misfit model must find no correlation (inflation near 1,
``n_eff`` near ``n``); with a correlated misfit field added, the adjustment must widen
the posterior to the sandwich covariance, exactly in every direction.
"""

import numpy as np
import pytest

from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.control_variate import loglike_derivatives
from sgdstat.posterior.density import Coordinates
from sgdstat.posterior.misfit import simulate_field
from sgdstat.posterior.scale import (
    METHODS,
    honest_scale,
    residuals_and_gradients,
    score_residuals,
)
from sgdstat.synth import NoiseModel, synthesize

DIMS = (18, 18, 36)


def _channel(misfit: float, seed: int):
    material = synthesize("ggx", "green-plastic", dims=DIMS, noise=NoiseModel(kind="none"),
                          seed=seed, name="green-plastic")
    data = material.channel("green")
    rng = np.random.default_rng(seed)
    t = np.cbrt(data.value) + 0.01 * rng.standard_normal(len(data))
    if misfit:
        u = simulate_field(DIMS, (3.0, 3.0, 40.0), rng)[(data.i, data.j, data.k)]
        t = t + misfit * u
    data = data.take(np.arange(len(data)), value=t**3)
    fit = fit_channel(data, "ggx", subsample=None)
    full = Likelihood(data, "ggx")
    space = full.space
    fitted = space.project({n: np.array([fit.params[n]]) for n in space.names})
    coords = Coordinates(space, space.to_box(fitted).reshape(-1), space.active(fitted))
    return data, full, coords


def _scale(method, data, full, coords):
    return honest_scale(method, full, coords, np.column_stack([data.i, data.j, data.k]), DIMS)


def test_iid_noise_needs_no_correction():
    data, full, coords = _channel(0.0, seed=1)
    hs = _scale("sandwich", data, full, coords)
    assert hs.n == len(data)
    # white: all of the variance in the nugget, or lengths far below one cell
    assert max(hs.misfit.correlation(a, 1) for a in range(3)) < 0.1
    assert np.all(hs.inflation < 1.6), hs.inflation
    assert hs.n_eff > 0.6 * hs.n
    assert hs.n_eff_range[0] <= hs.n_eff <= hs.n_eff_range[1]


def test_the_adjusted_curvature_is_the_sandwich_precision():
    """C^T H C = H J^-1 H on the free model coordinates: the adjusted likelihood's
    posterior has the sandwich covariance H^-1 J H^-1, with the inflation reported."""
    data, full, coords = _channel(0.03, seed=2)
    hs = _scale("sandwich", data, full, coords)
    k = len(hs.names)
    h = -loglike_derivatives(full, coords.y_hat, coords="box")[2][:k, :k]
    c = hs.adjustment.matrix[:k, :k]
    eig = np.sort(np.linalg.eigvals(np.linalg.solve(c.T @ h @ c, h)).real)
    np.testing.assert_allclose(eig, hs.inflation, rtol=1e-6)  # V H has the inflations
    assert hs.inflation.min() >= 1.0 and hs.inflation.max() > 20
    assert hs.n_eff < 0.1 * hs.n and set(hs.n_eff_params) == set(hs.names)
    np.testing.assert_array_equal(hs.adjustment.matrix[k:, k:], np.eye(1))  # sigma as is
    d = hs.as_dict()
    assert d["method"] == "sandwich" and len(d["misfit"]["autocorrelation"]) == 3


def test_methods():
    data, full, coords = _channel(0.03, seed=2)
    none = _scale("none", data, full, coords)
    assert none.temper == 1.0 and none.adjustment is None and none.n_eff == none.n
    temper = _scale("temper", data, full, coords)
    assert temper.adjustment is None
    assert temper.temper == pytest.approx(temper.n_eff / temper.n)
    assert METHODS == ("sandwich", "temper", "none")
    with pytest.raises(ValueError, match="honest-scale method"):
        _scale("power", data, full, coords)


def test_score_residuals_and_gradients_against_finite_differences_of_the_loglike():
    data, full, coords = _channel(0.0, seed=3)
    space = full.space
    y = coords.y_hat + 0.02 * np.abs(coords.y_hat)  # away from the fit: a sizeable gradient
    natural = space.box_to_natural(y[None])
    r, g = residuals_and_gradients(full, y)
    score = g.T @ (full.weight * score_residuals(full, r, natural))
    grad = loglike_derivatives(full, y, coords="box")[1][: len(space.model_names)]
    np.testing.assert_allclose(score, grad, rtol=1e-5)
