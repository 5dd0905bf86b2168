"""Posterior-predictive summaries for reports: BRDF lobes, Fresnel curves, residual maps.

Pure NumPy; the report layer only plots what these return. Quantiles are equal-tailed,
computed across posterior draws (axis 0).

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
