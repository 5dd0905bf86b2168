"""Posterior-predictive summaries for reports: BRDF lobes, Fresnel curves, residual maps.

Pure NumPy; the report layer only plots what these return. Quantiles are equal-tailed,
computed across posterior draws (axis 0).

Two kinds of band: :func:`brdf_quantiles` is the credible band of the model BRDF
(parameter uncertainty only); :func:`predictive_quantiles` is the posterior predictive
of a new measurement, which adds the likelihood's noise to each draw in the likelihood's
transformed scale (cube root, or ``ln(1 + rho cos theta_i)``; see
:mod:`sgdstat.fit.likelihood`) and maps back to 1/sr.

Incidence-plane convention (the seed's lobe plots): the light is at polar angle
``theta_i`` in the x-z plane, ``wi = (sin theta_i, 0, cos theta_i)``; the viewer sweeps
the same plane, ``wo = (-sin theta_o, 0, cos theta_o)`` with signed ``theta_o`` in
(-pi/2, pi/2), so ``theta_o = theta_i`` is the mirror direction.
"""

from __future__ import annotations

import numpy as np

from sgdstat.geometry import half_diff_from_dirs
from sgdstat.models.cook_torrance import brdf
from sgdstat.models.fresnel import fresnel

__all__ = [
    "incidence_plane",
    "brdf_quantiles",
    "predictive_draws",
    "predictive_quantiles",
    "fresnel_quantiles",
    "residual_map",
    "draws_as_columns",
]


def incidence_plane(theta_i, theta_o):
    """Rusinkiewicz angles of incidence-plane configurations.

    Parameters
    ----------
    theta_i : float
        Light polar angle, radians.
    theta_o : array_like, shape ``(n,)``
        Signed viewing angles in (-pi/2, pi/2), radians.

    Returns
    -------
    theta_h, theta_d, phi_d : ndarray, shape ``(n,)``
        ``phi_d`` folded into [0, pi) by reciprocity, as in MERL tables.
    """
    theta_o = np.asarray(theta_o, float)
    wi = np.array([np.sin(theta_i), 0.0, np.cos(theta_i)])
    wo = np.stack([-np.sin(theta_o), np.zeros_like(theta_o), np.cos(theta_o)], axis=-1)
    theta_h, theta_d, phi_d, _ = half_diff_from_dirs(np.broadcast_to(wi, wo.shape), wo)
    return theta_h, theta_d, np.mod(phi_d, np.pi)


def draws_as_columns(draws, names):
    """Turn a mapping of draw arrays ``(S,)`` into a parameter dict of ``(S, 1)`` columns."""
    return {k: np.asarray(draws[k], float).reshape(-1, 1) for k in names}


def brdf_quantiles(model, draws, theta_h, theta_d, phi_d, q=(0.025, 0.5, 0.975)):
    """Quantiles of the model BRDF over posterior draws.

    Parameters
    ----------
    model : str or Distribution
        ``"sgd"``, ``"beckmann"`` or ``"ggx"``.
    draws : mapping of str to array, each shape ``(S,)``
        Posterior draws of the model's parameters.
    theta_h, theta_d, phi_d : ndarray, shape ``(n,)``
        Evaluation angles, radians.
    q : sequence of float
        Probabilities of the quantiles.

    Returns
    -------
    ndarray, shape ``(len(q), n)``
        BRDF quantiles, 1/sr.
    """
    from sgdstat.models.distributions import get_distribution

    dist = get_distribution(model) if isinstance(model, str) else model
    values = brdf(dist, draws_as_columns(draws, dist.param_names), theta_h, theta_d, phi_d)
    return np.quantile(np.atleast_2d(values), q, axis=0)


def predictive_draws(model, kind, draws, theta_h, theta_d, phi_d, *, seed):
    """Draws of new measurements at the given angles, in the likelihood's transformed scale.

    For each draw ``s`` the model BRDF ``f_s`` is transformed with the likelihood's ``T``
    (:func:`sgdstat.data.scales.transform`: ``cbrt`` for ``gaussian_cbrt`` and
    ``student_t_cbrt``, ``ln(1 + f cos theta_i)`` for ``gaussian_log``) and one noise
    value per angle is added (``sigma_s N(0, 1)``, or ``sigma_s t_{nu_s}`` for Student-t).

    Parameters
    ----------
    model : str
        ``"sgd"``, ``"beckmann"`` or ``"ggx"``.
    kind : {"gaussian_cbrt", "student_t_cbrt", "gaussian_log"}
    draws : mapping of str to array, each shape ``(S,)``
        Posterior draws of the model and noise parameters (``sigma``, and ``nu`` for
        Student-t).
    theta_h, theta_d, phi_d : ndarray, shape ``(n,)``
        Evaluation angles, radians.
    seed : int or numpy.random.Generator
        Seed of the noise.

    Returns
    -------
    ndarray, shape ``(S, n)``
        ``T(f_s) + noise`` (sr^-1/3 for the cube-root kinds); NaN below the horizon for
        ``gaussian_log``.
    """
    from sgdstat.data.scales import transform
    from sgdstat.geometry import cos_theta_io
    from sgdstat.models.distributions import get_distribution

    if kind not in ("gaussian_cbrt", "student_t_cbrt", "gaussian_log"):
        raise ValueError(f"unknown likelihood kind {kind!r}")
    dist = get_distribution(model)
    f = np.atleast_2d(brdf(dist, draws_as_columns(draws, dist.param_names), theta_h, theta_d,
                           phi_d))
    sigma = np.asarray(draws["sigma"], float).reshape(-1, 1)
    rng = np.random.default_rng(seed)
    if kind == "student_t_cbrt":
        nu = np.asarray(draws["nu"], float).reshape(-1, 1)
        eps = sigma * rng.standard_t(np.broadcast_to(nu, f.shape))
    else:
        eps = sigma * rng.standard_normal(f.shape)
    cos_i = cos_theta_io(np.asarray(theta_h, float), np.asarray(theta_d, float),
                         np.asarray(phi_d, float))[0]
    return transform(kind, f, np.where(cos_i > 0, cos_i, np.nan)) + eps


def predictive_quantiles(model, kind, draws, theta_h, theta_d, phi_d, *, seed,
                         q=(0.025, 0.5, 0.975)):
    """Quantiles of the posterior predictive of a measurement at the given angles.

    :func:`predictive_draws` mapped back to 1/sr with ``T^-1``.

    Parameters
    ----------
    model, kind, draws, theta_h, theta_d, phi_d, seed
        As for :func:`predictive_draws`.
    q : sequence of float

    Returns
    -------
    ndarray, shape ``(len(q), n)``
        Predictive quantiles, 1/sr (may be negative for the cube-root kinds, whose
        Gaussian noise is unbounded).
    """
    from sgdstat.data.scales import inverse_transform
    from sgdstat.geometry import cos_theta_io

    t = predictive_draws(model, kind, draws, theta_h, theta_d, phi_d, seed=seed)
    cos_i = cos_theta_io(np.asarray(theta_h, float), np.asarray(theta_d, float),
                         np.asarray(phi_d, float))[0]
    values = inverse_transform(kind, t, np.where(cos_i > 0, cos_i, np.nan))
    return np.quantile(values, q, axis=0)


def fresnel_quantiles(draws, theta_d, q=(0.025, 0.5, 0.975)):
    """Quantiles of the seed's Fresnel curve F(theta_d) over draws of ``F0`` and ``F1``.

    Returns
    -------
    ndarray, shape ``(len(q), n)``
    """
    cols = draws_as_columns(draws, ("F0", "F1"))
    values = fresnel(np.cos(np.asarray(theta_d, float)), cols["F0"], cols["F1"])
    return np.quantile(values, q, axis=0)


def residual_map(i, j, residual, shape):
    """Mean residual per (theta_h, theta_d) bin, averaged over phi_d.

    Parameters
    ----------
    i, j : ndarray of int, shape ``(n,)``
        theta_h and theta_d bin indices of each sample.
    residual : ndarray, shape ``(n,)``
    shape : tuple of int
        ``(n_theta_h, n_theta_d)``.

    Returns
    -------
    ndarray, shape ``shape``
        Mean residual; NaN where a bin has no sample.
    """
    total = np.zeros(shape)
    count = np.zeros(shape)
    np.add.at(total, (i, j), residual)
    np.add.at(count, (i, j), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.where(count > 0, count, 1.0), np.nan)
