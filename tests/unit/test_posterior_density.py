"""Unit tests of sgdstat.posterior.density: coordinates, pinning, the likelihood point and
the vectorised log density."""

import numpy as np
import pytest

from sgdstat.fit.transforms import parameter_space
from sgdstat.posterior.density import Coordinates, LogPosterior, pinned_parameters
from sgdstat.posterior.priors import Prior
from sgdstat.posterior.scale import LinearAdjustment


def test_pinning_rules():
    assert pinned_parameters([]) == {}
    assert pinned_parameters(["F0-F1<=c"]) == {"F1": "tied"}
    assert pinned_parameters(["F0>=lo", "F0-F1<=c"]) == {"F0": "fixed", "F1": "fixed"}
    assert pinned_parameters(["p>=lo", "rho_s>=lo"]) == {"p": "fixed", "rho_s": "fixed"}


def test_coordinates_without_pins_are_the_box_coordinates():
    space = parameter_space("sgd")
    coords = Coordinates(space)
    assert coords.names == space.names and coords.ndim == space.ndim
    nat = Prior(space.names).sample(5, seed=1)
    x = coords.from_natural(nat)
    np.testing.assert_allclose(x, space.to_box(nat))
    back = coords.to_natural(x)
    for k in space.names:
        np.testing.assert_allclose(back[k], nat[k], rtol=1e-13)
    log = [j for j, n in enumerate(space.names) if n in space.log_scale]
    np.testing.assert_allclose(coords.log_jacobian(x), x[:, log].sum(axis=1))


def test_a_tied_F1_follows_F0_and_fixed_parameters_keep_their_fit():
    space = parameter_space("sgd")
    fit = {"rho_d": 0.1, "rho_s": 0.5, "alpha": 0.2, "p": 0.0, "F0": 0.3, "F1": -0.7,
           "sigma": 0.01}
    y_hat = space.to_box(fit)
    coords = Coordinates(space, y_hat, space.active(fit))
    assert coords.pinned == {"p": "fixed", "F1": "tied"}
    assert coords.names == ("rho_d", "rho_s", "alpha", "F0", "sigma")
    x = coords.x_hat + np.array([[0.01, 0.0, 0.0, 0.05, 0.0]])
    nat = coords.to_natural(x)
    assert nat["p"][0] == 0.0  # fixed on its bound
    assert nat["F0"][0] - nat["F1"][0] == pytest.approx(1.0, abs=1e-15)  # still on F0-F1=1
    assert nat["F0"][0] == pytest.approx(0.35)
    with pytest.raises(ValueError, match="y_hat"):
        Coordinates(space, None, ["p>=lo"])


def test_log_posterior_adds_prior_jacobian_and_tempered_likelihood():
    space = parameter_space("sgd", "gaussian_cbrt")
    prior = Prior(space.names)
    calls = []

    def loglike(natural):
        calls.append(natural["alpha"].shape)
        return -np.ones(natural["alpha"].shape[0]) * 10.0

    nat = prior.sample(6, seed=2)
    coords = Coordinates(space)
    x = coords.from_natural(nat)
    post = LogPosterior(loglike, space, prior, temper=0.25)
    np.testing.assert_allclose(post(x), prior.log_prob(nat) + coords.log_jacobian(x) - 2.5,
                               rtol=1e-13)
    assert calls == [(6, 1)]  # one batched call with (nw, 1) columns
    assert post.names == space.names


def test_log_posterior_skips_likelihood_outside_prior():
    space = parameter_space("ggx", "gaussian_cbrt")
    prior = Prior(space.names, {"fresnel": {"f0_max": 1.0, "f_normal_min": 0.0}})
    nat = prior.sample(4, seed=1)
    nat["F0"] = np.array([0.5, 2.0, 0.5, 0.5])  # second walker outside F0 <= 1
    nat["F1"] = nat["F0"] - 0.5  # F(0) = F0 - F1 = 0.5 inside [0, 1]
    seen = []

    def loglike(natural):
        seen.append(natural["F0"].ravel().copy())
        return np.zeros(natural["F0"].shape[0])

    out = LogPosterior(loglike, space, prior)(space.to_box(nat))
    assert out[1] == -np.inf and np.all(np.isfinite(out[[0, 2, 3]]))
    assert seen[0].size == 3
    with pytest.raises(ValueError, match="temper"):
        LogPosterior(loglike, space, prior, temper=0.0)


def test_the_likelihood_point_is_adjusted_and_kept_feasible():
    """u = x_hat + C (x - x_hat), then projected: a fit on F0 - F1 = 1 whose contraction
    crosses the constraint is moved back onto it (the likelihood beyond it may rise)."""
    space = parameter_space("ggx")
    fit = {"rho_d": 0.1, "rho_s": 0.5, "alpha": 0.2, "F0": 0.4, "F1": -0.6, "sigma": 0.01}
    coords = Coordinates(space, space.to_box(fit))
    matrix = np.eye(space.ndim)
    matrix[3, 4] = -0.5  # F0 of u depends on F1 of x
    post = LogPosterior(None, coords, Prior(space.names),
                        adjustment=LinearAdjustment(coords.x_hat, matrix))
    x = coords.x_hat + np.array([[0.0, 0.0, 0.0, 0.0, -0.2, 0.0]])  # F1 lower: F0-F1 = 1.2
    u = space.box_to_natural(post.likelihood_point(x))
    assert u["F0"][0] == pytest.approx(0.5)
    assert u["F0"][0] - u["F1"][0] == pytest.approx(1.0)  # projected onto the constraint
    np.testing.assert_allclose(post.likelihood_point(coords.x_hat[None]),
                               space.to_box(fit)[None], rtol=1e-14)
