"""The workflow's G1 refit of one channel: the fit at the maximum-likelihood ``(alpha, p)``,
the fits over posterior draws, their intervals and the stored band (the G1 JSON of
``docs/outputs.md``)."""

from __future__ import annotations

import math

import numpy as np

from sgdstat.g1fit.minimax import fit_g1
from sgdstat.g1fit.posterior import propagate

__all__ = ["G1_QUANTITIES", "g1_band_theta", "g1_posterior_refit"]

G1_QUANTITIES = ("lambda", "c", "log10_c", "k", "theta0", "max_err", "rms_err")
"""Quantities of the G1 approximation summarised over the posterior draws."""


def g1_band_theta(n_uniform: int = 91, n_grazing: int = 90) -> np.ndarray:
    """Angles of the stored G1 band, radians: equispaced on ``[0, pi/2]`` plus angles
    geometric in ``pi/2 - theta`` from 1e-5 to 0.5 rad (the drop near grazing)."""
    w = np.concatenate([np.geomspace(1e-5, 0.5, n_grazing),
                        0.5 * np.pi - np.linspace(0.0, 0.5 * np.pi, n_uniform)])
    return np.unique(np.clip(0.5 * np.pi - w, 0.0, 0.5 * np.pi))


def _interval(values, level: float) -> dict:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    tail = 0.5 * (1.0 - level)
    if v.size == 0:
        return {"median": math.nan, "lower": math.nan, "upper": math.nan}
    lo, med, hi = np.quantile(v, [tail, 0.5, 1.0 - tail])
    return {"median": float(med), "lower": float(lo), "upper": float(hi)}


def g1_posterior_refit(alpha_draws, p_draws, *, alpha_ml: float, p_ml: float, material: str,
                       channel: str, level: float = 0.95, theta=None, band_theta=None,
                       n_polish: int = 3) -> dict:
    """Fit the G1 approximation at the maximum-likelihood ``(alpha, p)`` and over draws.

    Calls :func:`~.minimax.fit_g1` at the ML point and
    :func:`~.posterior.propagate` over the draws (which also fits at the posterior
    median), and summarises each quantity of :data:`G1_QUANTITIES` by the median and
    equal-tailed ``level`` interval of its per-draw values (``c`` from the per-draw
    ``c``; non-finite values are left out).

    Parameters
    ----------
    alpha_draws, p_draws : array_like, shape (n,)
        Posterior draws of the SGD ``alpha`` and ``p``.
    alpha_ml, p_ml : float
        Maximum-likelihood ``alpha`` and ``p``.
    material, channel : str
        Labels written to the result and used in messages.
    level : float
        Probability of the intervals and of the pointwise band.
    theta : array_like, optional
        Fit grid, radians (default :func:`~.curve.theta_grid`).
    band_theta : array_like, optional
        Angles of the stored band, radians (default :func:`g1_band_theta`).
    n_polish : int
        Minimax polishes of each multi-start fit.

    Returns
    -------
    dict
        JSON-ready: ``material, channel, level, n_draws``; ``point`` (the fit at the ML
        point: ``alpha, p`` and :meth:`G1Fit.to_dict`); ``posterior_median_fit`` (the
        same at the posterior median); ``draws`` (column name to list, one entry per
        draw: ``alpha, p, lambda, c, log10_c, k, theta0, max_err, rms_err, status``);
        ``intervals`` (quantity to ``median, lower, upper``); ``band`` (``theta``,
        radians, and the pointwise ``lower, median, upper`` of the fitted approximation
        over the draws, plus ``exact_ml``, the exact ``G1`` at the ML point, and
        ``exact_lower, exact_upper``, the pointwise band of the exact ``G1`` over the
        draws).
    """
    from sgdstat.models.sgd import sgd_G1

    alpha = np.asarray(alpha_draws, dtype=float)
    p = np.asarray(p_draws, dtype=float)
    where = f"material {material!r}, channel {channel}"
    if alpha.size < 2:
        raise ValueError(f"{where}: need at least 2 posterior draws for the G1 refit")
    if not (np.all(alpha > 0) and np.all(p >= 0)):
        raise ValueError(f"{where}: draws need alpha > 0 and p >= 0")
    band_theta = g1_band_theta() if band_theta is None else np.asarray(band_theta, float)
    point = fit_g1(float(alpha_ml), float(p_ml), theta=theta, n_polish=n_polish)
    prop = propagate(alpha, p, theta=theta, band_theta=band_theta, level=level,
                     n_polish=n_polish)
    exact = sgd_G1(band_theta[None, :], alpha[:, None], p[:, None])
    tail = 0.5 * (1.0 - level)
    exact_lo, exact_hi = np.quantile(exact, [tail, 1.0 - tail], axis=0)
    draws = prop.draws
    return {
        "material": material,
        "channel": channel,
        "level": level,
        "n_draws": int(alpha.size),
        "point": {"alpha": float(alpha_ml), "p": float(p_ml), **point.to_dict()},
        "posterior_median_fit": {"alpha": float(np.median(alpha)), "p": float(np.median(p)),
                                 **prop.reference.to_dict()},
        "draws": {col: draws[col].tolist() for col in draws.columns},
        "intervals": {q: _interval(draws[q], level) for q in G1_QUANTITIES},
        "band": {
            "theta": band_theta.tolist(),
            "lower": prop.band_lower.tolist(),
            "median": prop.band_median.tolist(),
            "upper": prop.band_upper.tolist(),
            "exact_ml": np.asarray(sgd_G1(band_theta, float(alpha_ml), float(p_ml))).tolist(),
            "exact_lower": exact_lo.tolist(),
            "exact_upper": exact_hi.tolist(),
        },
    }
